import sys

from dpdesign.cli import main

sys.exit(main())
