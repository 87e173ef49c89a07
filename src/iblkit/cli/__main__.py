from iblkit.cli import entry

entry()
