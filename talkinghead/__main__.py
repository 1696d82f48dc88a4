from talkinghead.cli import run

if __name__ == "__main__":   # importing the module (Sphinx autosummary does) must not run the CLI
    run()
