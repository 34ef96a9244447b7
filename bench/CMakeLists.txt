# bench: benchmark drivers are subcommands of limoe_train (see tools/); this folder holds extra ones.
