# `python -m fwexp <command> --help`: Hydra's help, named for the command (fwexp/cli.py selects it
# and prints the command's one-line description first).
app_name: fwexp ${hydra.job.name}
header: |
  usage: python -m fwexp ${hydra.job.name} [key=value ...] [-m]   (python -m fwexp --help: every command)
footer: |
  Every key is commented in conf/. Hydra's own flags: python -m fwexp ${hydra.job.name} --hydra-help
template: |
  ${hydra.help.header}
  == Configuration groups ==
  Compose your configuration from those groups (group=option)

  $APP_CONFIG_GROUPS

  == Config ==
  Override anything in the config (foo.bar=value)

  $CONFIG

  ${hydra.help.footer}
