"""One module per `swingloop` command: NAME, HELP, add_arguments(parser), run(args)."""
