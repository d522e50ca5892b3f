"""The `oih` command line (Typer): one module per command group; a command checks its
options and calls the library, which does the work.

- main.py    the entry point: mounts the groups, turns user errors into one `error:` line
- errors.py  UserError and the checks of option values and output paths
- nets.py    `oih nets list | build | show`
- drive.py   `oih drive rollout | plot | train | eval | curves`
- nav.py     `oih nav scenes | rollout | prepare | cache | perception | prior | train |
             eval | value-error`
- report.py  `oih report drive | nav | table | curves | value-error | maps | html`
- bench.py   `oih bench drive | nav | train | all`
- sweep.py   `oih sweep PRESET`; presets/ holds the shipped presets, sweeps/ the runner
"""
