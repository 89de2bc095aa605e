#!/usr/bin/python3
"""it_srv_pg_callbacks_faults_slow.py - the "faults" part of it_srv_pg_callbacks.py as a test of
its own, labelled slow so that the sanitizer pass of `make test` skips it: about 55 s, 37 s of
them waiting out the killed api node's callback lease, which ASan does not make more telling.
The release pass runs it; the steady part (it_srv_pg_callbacks.py) runs in both passes.

Usage: it_srv_pg_callbacks_faults_slow.py BIN_DIR SOURCE_DIR WORK_DIR
"""
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
os.execv(sys.executable, [sys.executable, os.path.join(here, "it_srv_pg_callbacks.py")]
         + sys.argv[1:4] + ["faults"])
