"""Command-line tools of the product: bringup and its launcher, demo recording and conversion."""
