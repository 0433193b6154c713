# python -m fwexp report runs=[DIR,...]: Bøhn-format tables of evaluate runs, beside the published numbers.
#   python -m fwexp report runs=multirun/evaluate/2026-01-02/09-00-00        # one dir: no brackets needed
#   python -m fwexp report 'runs=[outputs/evaluate/2026-01-01/10-00-00,multirun/evaluate/2026-01-02/09-00-00]'
#   python -m fwexp report report.paper=multirun/paper report.out=docs/paper report.page=docs/PAPER.md report.figures=docs/figures/paper  # make paper's last step
defaults:
  - report_schema
  - paths: default            # hydra run/sweep dirs (conf/paths/)
  - _self_

runs: []                  # run dirs or multirun dirs; every metrics.json below them is one row
report:
  out: null               # directory for report.md; null: this run's Hydra dir
  title: fwexp evaluation report
  reference: true         # add the published Bøhn et al. 2019 rows (fwexp/eval/reporting.py PUBLISHED)
  include_tuning: false   # keep runs flown on a `purpose: tuning` scenario set (never a test result)
  paper: null             # a folder `make paper` filled: write the tables of docs/PAPER.md (<name>.md each, into
                          #   report.out) instead of report.md, from its layout (fwexp/eval/paper_page.py); runs unused
  page: null              # with paper: a page whose `<!-- make paper: NAME -->` blocks get the tables; null: none
  figures: null           # with paper: a folder its figures are drawn into (fwexp/eval/paper_figures.py); null: none
hydra:
  job:
    name: report                  # names its run dirs (outputs/report/..., conf/paths/default.yaml) and its --help
