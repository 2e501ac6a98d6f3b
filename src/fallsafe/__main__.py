from fallsafe.cli import main

main()
