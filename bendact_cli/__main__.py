from bendact_cli.cli.app import main

main()
