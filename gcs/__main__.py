"""`python -m gcs`: the `tidehold-gcs` command line."""

import sys

from gcs.cli import main

sys.exit(main())
