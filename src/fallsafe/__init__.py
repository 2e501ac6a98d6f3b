"""fallsafe: learning and evaluating control policies for fall prevention and safe falling."""

import fallsafe.tasks  # noqa: F401  registers the fallsafe/... gymnasium ids

__version__ = "0.1.0"
