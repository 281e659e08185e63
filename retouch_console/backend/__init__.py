"""Everything behind the page: control, plants, runtime, recordings, hardware, tasks."""
