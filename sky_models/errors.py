"""The one error type for bad user input, shared by every layer."""


class InputError(ValueError):
    """Invalid user input (parameters, files, coordinates): the message says what and where."""
