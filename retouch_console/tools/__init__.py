"""Tools that measure the product: benchmarks (``retouch-console bench NAME``)."""
