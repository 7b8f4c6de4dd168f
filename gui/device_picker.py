"""Pick a device (simulator, serial port, HID device, Senso provider, replay file), connect, see its stats.

The fields of each kind compose a device URL (the same URLs as the CLI, see :mod:`glove_io.device`)
in an editable line; Connect uses that line, so any URL can be typed in directly. Listing serial ports and
HID devices can take a while (a busy USB bus), so it runs on a thread of its own and fills the lists when
it is done.
"""

from __future__ import annotations

import logging
import threading
from urllib.parse import urlencode

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (
    QComboBox,
    QFileDialog,
    QFormLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QSpinBox,
    QStackedWidget,
    QVBoxLayout,
    QWidget,
)

from glove_io.device import DeviceStats
from glove_io.devices import listing
from glove_io.labels import ACTIONS, EMOTIONS

KINDS: tuple[tuple[str, str], ...] = (
    ("sim", "Simulated glove"),
    ("serial", "Serial port"),
    ("hid", "HID device"),
    ("senso-tcp", "Senso provider"),
    ("replay", "Replay file"),
)
_ANY = "(cycle)"

log = logging.getLogger(__name__)


def serial_port_choices() -> list[tuple[str, str]]:
    """(device path, description) per serial port (glove_io.devices.listing)."""
    try:
        ports = listing.list_serial_ports()
    except Exception:  # a platform where pyserial cannot enumerate: type the path instead
        return []
    return [(p.detail.get("device", ""), p.name) for p in ports]


def hid_device_choices() -> list[tuple[str, str]]:
    """(``VID:PID``, product name) per HID device, without duplicates (one per interface is listed)."""
    seen: dict[str, str] = {}
    for d in listing.list_hid_devices([]):
        seen.setdefault(d.url.removeprefix("hid://"), d.name)
    return sorted(seen.items())


class DevicePicker(QGroupBox):
    connect_requested = Signal(str)
    disconnect_requested = Signal()
    ports_listed = Signal(object, object)  # (serial choices, HID choices), from the listing thread

    def __init__(self, parent=None) -> None:
        super().__init__("Device", parent)
        self.kind = QComboBox()
        for key, label in KINDS:
            self.kind.addItem(label, key)
        self.pages = QStackedWidget()
        self._build_sim_page()
        self._build_serial_page()
        self._build_hid_page()
        self._build_senso_page()
        self._build_replay_page()
        self.url_edit = QLineEdit()
        self.url_edit.setToolTip("Device URL; edit it directly for options the fields do not show")
        self.connect_button = QPushButton("Connect")
        self.disconnect_button = QPushButton("Disconnect")
        self.connect_button.clicked.connect(lambda: self.connect_requested.emit(self.url()))
        self.disconnect_button.clicked.connect(self.disconnect_requested.emit)
        buttons = QHBoxLayout()
        buttons.addWidget(self.connect_button)
        buttons.addWidget(self.disconnect_button)

        self.stats_labels: dict[str, QLabel] = {}
        stats = QFormLayout()
        for key, label in (("state", "State"), ("frames_per_s", "Frames/s"), ("frames", "Frames"),
                           ("dropped", "Dropped"), ("errors", "Errors"), ("reconnects", "Reconnects"),
                           ("last_error", "Last error")):
            value = QLabel("-")
            value.setWordWrap(True)
            self.stats_labels[key] = value
            stats.addRow(label, value)

        layout = QVBoxLayout(self)
        layout.addWidget(self.kind)
        layout.addWidget(self.pages)
        layout.addWidget(self.url_edit)
        layout.addLayout(buttons)
        layout.addLayout(stats)
        self.kind.currentIndexChanged.connect(self._on_kind)
        self._on_kind(0)

    # --- pages, one per kind -------------------------------------------------------------------
    def _page(self) -> QFormLayout:
        page = QWidget()
        form = QFormLayout(page)
        form.setContentsMargins(0, 0, 0, 0)
        self.pages.addWidget(page)
        return form

    def _build_sim_page(self) -> None:
        form = self._page()
        self.sim_action = QComboBox()
        self.sim_action.addItems([_ANY, *ACTIONS])
        self.sim_emotion = QComboBox()
        self.sim_emotion.addItems(EMOTIONS)
        self.sim_emotion.setCurrentText("neutral")
        self.sim_emotion.setToolTip("The emotion the simulated performer plays (the input, not the target)")
        self.sim_rate = QSpinBox()
        self.sim_rate.setRange(10, 1000)
        self.sim_rate.setValue(120)
        self.sim_rate.setSuffix(" Hz")
        form.addRow("Action", self.sim_action)
        form.addRow("Performed as", self.sim_emotion)
        form.addRow("Rate", self.sim_rate)
        for w in (self.sim_action, self.sim_emotion):
            w.currentIndexChanged.connect(self._compose)
        self.sim_rate.valueChanged.connect(self._compose)

    def _build_serial_page(self) -> None:
        form = self._page()
        self.serial_port = QComboBox()
        self.serial_port.setEditable(True)
        self.serial_baud = QComboBox()
        self.serial_baud.setEditable(True)
        self.serial_baud.addItems(["921600", "460800", "230400", "115200"])
        self.serial_protocol = QComboBox()
        self.serial_protocol.addItems(["binary", "senso"])
        refresh = QPushButton("Refresh")
        refresh.clicked.connect(self.refresh_ports)
        row = QHBoxLayout()
        row.addWidget(self.serial_port, 1)
        row.addWidget(refresh)
        form.addRow("Port", row)
        form.addRow("Baud", self.serial_baud)
        form.addRow("Protocol", self.serial_protocol)
        for w in (self.serial_port, self.serial_baud, self.serial_protocol):
            w.currentTextChanged.connect(self._compose)

    def _build_hid_page(self) -> None:
        form = self._page()
        self.hid_device = QComboBox()
        self.hid_device.setEditable(True)
        self.hid_device.setToolTip("VID:PID in hex, or a hidraw path")
        refresh = QPushButton("Refresh")
        refresh.clicked.connect(self.refresh_ports)
        row = QHBoxLayout()
        row.addWidget(self.hid_device, 1)
        row.addWidget(refresh)
        form.addRow("Device", row)
        self.hid_device.currentTextChanged.connect(self._compose)

    def _build_senso_page(self) -> None:
        form = self._page()
        self.senso_host = QLineEdit("127.0.0.1")
        self.senso_port = QSpinBox()
        self.senso_port.setRange(1, 65535)
        self.senso_port.setValue(53450)
        form.addRow("Host", self.senso_host)
        form.addRow("Port", self.senso_port)
        self.senso_host.textChanged.connect(self._compose)
        self.senso_port.valueChanged.connect(self._compose)

    def _build_replay_page(self) -> None:
        form = self._page()
        self.replay_path = QLineEdit()
        browse = QPushButton("Open...")
        browse.clicked.connect(self._browse_replay)
        self.replay_speed = QComboBox()
        self.replay_speed.setEditable(True)
        self.replay_speed.addItems(["1", "0.5", "2", "4"])
        row = QHBoxLayout()
        row.addWidget(self.replay_path, 1)
        row.addWidget(browse)
        form.addRow("File", row)
        form.addRow("Speed", self.replay_speed)
        self.replay_path.textChanged.connect(self._compose)
        self.replay_speed.currentTextChanged.connect(self._compose)

    def _browse_replay(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open a recording", self.replay_path.text(),
                                              "Recordings (*.mcap *.csv *.bvh);;All files (*)")
        if path:
            self.replay_path.setText(path)

    # --- URL ---------------------------------------------------------------------------------
    def refresh_ports(self) -> None:
        """List serial ports and HID devices on a thread; the lists are filled when it is done."""
        if getattr(self, "_listing", None) is not None and self._listing.is_alive():
            return
        if not getattr(self, "_listing_connected", False):
            self.ports_listed.connect(self._fill_ports)  # queued: runs on the GUI thread
            self._listing_connected = True

        def list_ports() -> None:
            try:
                serial = serial_port_choices()
                try:
                    hid = hid_device_choices()
                except Exception:
                    log.warning("listing HID devices failed", exc_info=True)
                    hid = []
                self.ports_listed.emit(serial, hid)
            except RuntimeError:  # the widget went away while listing
                log.debug("device list arrived after the picker closed", exc_info=True)

        self._listing = threading.Thread(target=list_ports, name="gui-list-devices", daemon=True)
        self._listing.start()

    def _fill_ports(self, serial: list[tuple[str, str]], hid: list[tuple[str, str]]) -> None:
        current = self.serial_port.currentText()
        self.serial_port.clear()
        for path, name in serial:
            self.serial_port.addItem(path)
            self.serial_port.setItemData(self.serial_port.count() - 1, name, Qt.ItemDataRole.ToolTipRole)
        if current:
            self.serial_port.setCurrentText(current)
        current = self.hid_device.currentText()
        self.hid_device.clear()
        for key, name in hid:
            self.hid_device.addItem(f"{key}  {name}".strip(), key)
        if current:
            self.hid_device.setCurrentText(current)

    def _on_kind(self, index: int) -> None:
        self.pages.setCurrentIndex(index)
        if self.kind.currentData() in ("serial", "hid"):
            self.refresh_ports()
        self._compose()

    def _compose(self, *_: object) -> None:
        kind = self.kind.currentData()
        if kind == "sim":
            params = {}
            if self.sim_action.currentText() != _ANY:
                params["action"] = self.sim_action.currentText()
            params["emotion"] = self.sim_emotion.currentText()
            params["rate"] = str(self.sim_rate.value())
            url = "sim://?" + urlencode(params)
        elif kind == "serial":
            port = self.serial_port.currentText().strip()
            options = {"baud": self.serial_baud.currentText().strip(),
                       "protocol": self.serial_protocol.currentText()}
            url = f"serial://{port}?" + urlencode(options)
        elif kind == "hid":
            words = self.hid_device.currentText().split()
            url = f"hid://{words[0] if words else ''}"
        elif kind == "senso-tcp":
            url = f"senso-tcp://{self.senso_host.text().strip()}:{self.senso_port.value()}"
        else:
            url = f"replay://{self.replay_path.text().strip()}?speed={self.replay_speed.currentText().strip()}"
        self.url_edit.setText(url)

    def url(self) -> str:
        return self.url_edit.text().strip()

    def set_url(self, url: str) -> None:
        """Show ``url`` (e.g. the one remembered from last time) and select its kind."""
        scheme = url.split("://", 1)[0]
        for i, (key, _) in enumerate(KINDS):
            if key == scheme:
                self.kind.blockSignals(True)
                self.kind.setCurrentIndex(i)
                self.pages.setCurrentIndex(i)
                self.kind.blockSignals(False)
        self.url_edit.setText(url)

    # --- stats ------------------------------------------------------------------------------
    def show_stats(self, stats: DeviceStats | None, state: str) -> None:
        self.stats_labels["state"].setText(state)
        if stats is None:
            for key in ("frames_per_s", "frames", "dropped", "errors", "reconnects"):
                self.stats_labels[key].setText("-")
            return
        self.stats_labels["frames_per_s"].setText(f"{stats.frames_per_s:.1f}")
        self.stats_labels["frames"].setText(str(stats.frames))
        self.stats_labels["dropped"].setText(str(stats.dropped))
        self.stats_labels["errors"].setText(str(stats.errors))
        self.stats_labels["reconnects"].setText(str(stats.reconnects))
        self.stats_labels["last_error"].setText(stats.last_error or "-")
