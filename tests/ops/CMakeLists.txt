# ops_tests: added by the ops work.
