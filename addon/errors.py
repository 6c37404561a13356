# SPDX-License-Identifier: GPL-3.0-or-later
"""The add-on's one error type for bad user input: its message is one line that names the problem."""


class BakeError(Exception):
    """Bad input to a bake: nothing has been written when this is raised."""
