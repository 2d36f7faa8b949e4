"""One router per resource: cycles, jobs, check, examples, health."""
