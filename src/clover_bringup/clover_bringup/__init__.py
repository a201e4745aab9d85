"""Configuration, bringup and the clover operator CLI."""
