"""``docs/results.md``: what the controller buys, measured, with one command.

* :mod:`safesync.report.studies`: the study files of ``configs/studies/`` and running them;
* :mod:`safesync.report.results_table`: the results table (CSV), written and read back;
* :mod:`safesync.report.figures`: the report's figures;
* :mod:`safesync.report.document`: the page, every number read from the table.
"""
