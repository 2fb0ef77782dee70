"""``python -m salrl.cli``: the same as the ``salrl`` command."""

from salrl.cli import main

if __name__ == "__main__":
    main()
