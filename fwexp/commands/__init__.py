"""The commands of ``python -m fwexp``: one thin module each, a ``check(cfg, env)`` and a
``run(cfg, out_dir)`` composing the machinery below; :mod:`fwexp.cli` names them. No command
imports another, and nothing below imports one."""
