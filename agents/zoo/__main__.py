"""``python -m agents.zoo export RUN_DIR DEST`` (see :func:`agents.zoo.main`)."""

from agents.zoo import main

raise SystemExit(main())
