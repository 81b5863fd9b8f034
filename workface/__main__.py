from workface.cli import main

raise SystemExit(main())
