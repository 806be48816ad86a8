"""Tools for developing against the bridge without the real thing: a mock VRChat
(docs/architecture.md)."""
