"""The verbs of the `caepso` command, one module each (as ros2cli's verbs are): HELP, DESCRIPTION,
add_arguments(parser) and main(args); launch_scripts.cli builds the parser from them and
dispatches. common holds what several verbs share (argument types, option groups, UsageError).
"""
