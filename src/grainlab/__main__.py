from grainlab.cli import entry

entry()
