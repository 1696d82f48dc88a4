import sys

from talkinghead.cli import main

if __name__ == "__main__":   # importing the module (Sphinx autosummary does) must not run the CLI
    sys.exit(main())
