"""User-facing errors: bad files and arguments, reported as one line with exit status 2."""


class UserError(Exception):
    """A problem with what the user gave (a file, an argument); its text is the whole report."""
