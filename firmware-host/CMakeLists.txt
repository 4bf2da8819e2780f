# firmware-host/: the stage device's host runtime: the toonstaged daemon (and its library,
# toonstage_host, which the CLI's client commands and the tests use) and the toonstage CLI.
add_subdirectory(daemon)
add_subdirectory(cli)
