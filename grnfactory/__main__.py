from grnfactory.cli import main

main()
