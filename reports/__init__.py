"""Reports: tables and figures from run directories, never from live objects.

- records.py       the run directory (run.json, episodes.csv, progress.csv, ...), written by
                   training, evaluation and rollouts
- runs.py          finding and loading run directories: find_runs, load_drive_run,
                   load_nav_run, read_progress
- metrics.py       the driving metrics of an episodes.csv
- drive_tables.py  `oih report drive`: rows of (scenario, method, emotion), mean ± std
- nav_tables.py    `oih report nav`: SPL, SR, SPL>5, SR>5 and the per-room table
- result_table.py  the one "mean ± std" cell; ResultTable with the best in bold and the
                   thesis' numbers (data/thesis_numbers.yaml), as .md, .csv, .tex, .html
- curves.py        training curves (drive, nav) and the value error per time step
- maps.py          road networks, trajectory maps, top-down house maps, episode frames
- page.py          the text of `oih report table` and the page of `oih report html`
"""
