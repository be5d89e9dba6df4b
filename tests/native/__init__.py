"""Native C stand-in FMUs (built with gcc at test time) and their tests."""
