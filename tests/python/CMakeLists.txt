# Python interop tests (Debian python3-torch at /usr/bin/python3): added by the ops work.
