"""Dataset layout and IO: scene shards, label shards, manifests."""
