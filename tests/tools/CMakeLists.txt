# Tool tests: run the real limoe_train binary and check exit codes and messages.
add_test(NAME tool.version COMMAND limoe_train --version)
set_tests_properties(tool.version PROPERTIES PASS_REGULAR_EXPRESSION "blas OpenBLAS")
add_test(NAME tool.help COMMAND limoe_train --help)
set_tests_properties(tool.help PROPERTIES PASS_REGULAR_EXPRESSION "Subcommands")
add_test(NAME tool.unknown_subcommand COMMAND limoe_train no-such-command)
set_tests_properties(tool.unknown_subcommand PROPERTIES WILL_FAIL TRUE)
