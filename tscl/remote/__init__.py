"""Results on object storage: a bucket as the store, leases instead of flock (docs/cluster.md)."""
