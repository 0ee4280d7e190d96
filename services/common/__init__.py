"""Plumbing shared by every service: Zenoh configuration, typed put/subscribe, asyncio bridge."""
