import sys

from cchsal.cli import main

sys.exit(main())
