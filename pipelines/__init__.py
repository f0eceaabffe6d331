"""drowsy pipelines: the library behind the ``drowsy`` command line.

Each stage is a plain function over data and a configuration dictionary; the CLI
(``drowsycli``) only parses arguments and shows progress.
"""

__version__ = "0.1.0"
