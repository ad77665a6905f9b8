from sitl.app.cli import main

raise SystemExit(main())
