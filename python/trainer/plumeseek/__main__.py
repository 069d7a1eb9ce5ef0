import sys

from plumeseek.cli import main

sys.exit(main())
