from eomotion.cli.app import main

raise SystemExit(main())
