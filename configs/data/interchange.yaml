# Any dataset in the interchange format (see data/README.md): data.loader.path=<file>
name: interchange
history: 50
loader:
  _target_: cpidlm.data.interchange.read_interchange
  path: ???
  negative_gaps: error
split:
  method: groups
  fractions: [0.6, 0.2, 0.2]
  seed: 0
  weight: groups
