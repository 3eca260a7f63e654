from ultraswarm.cli import main

raise SystemExit(main())
