from mjs_ism.cli import main

raise SystemExit(main())
