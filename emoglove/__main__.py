import sys

from emoglove.cli import main

sys.exit(main())
