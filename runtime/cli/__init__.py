"""The ``rotplate`` command line: options, printing, exit statuses.

Rule: the only stage that sees an ``argparse.Namespace``, prints to the
terminal for a command or decides an exit status; it turns options into
plain values for the stages below (all of them).
"""
