"""The access policy's decisions on Host and Origin values (pure; the live attacks are in
``test_access.py``)."""

from __future__ import annotations

import pytest
from seaskin_host.topside.access import AccessPolicy, RateLimiter, split_host


@pytest.mark.parametrize(("value", "parts"), [
    ("127.0.0.1:8080", ("127.0.0.1", 8080)), ("LOCALHOST", ("localhost", None)),
    ("[::1]:8080", ("::1", 8080)), ("[::1", None), ("a:b", None), ("", None),
    (":8080", None), ("x:80:80", None)])
def test_host_headers_are_split_strictly(value: str, parts: object) -> None:
    assert split_host(value) == parts


def test_hosts_and_origins_must_be_ours_at_our_port() -> None:
    policy, made = AccessPolicy.for_bind("127.0.0.1", extra_names=["rov-top", "localhost:9000"])
    assert not made and policy.token is None
    allowed = ["127.0.0.1:8080", "localhost:8080", "[::1]:8080", "ROV-TOP:8080",
               "localhost:9000"]
    refused = ["evil.example:8080", "127.0.0.1:8081", "127.0.0.1", "rov-top:9000",
               "localhost.evil:8080", "127.0.0.1:8080@evil", "", None]
    assert [h for h in allowed if not policy.host_allowed(h, 8080)] == []
    assert [h for h in refused if policy.host_allowed(h, 8080)] == []
    assert policy.origin_allowed("http://localhost:9000", 8080)
    assert policy.origin_allowed("http://[::1]:8080", 8080)
    for origin in ("null", "", None, "http://evil.example:8080", "ftp://localhost:8080",
                   "http://localhost:8080/path", "http://localhost:99999", "http://:8080"):
        assert not policy.origin_allowed(origin, 8080), origin


def test_beyond_loopback_commands_need_a_token() -> None:
    policy, made = AccessPolicy.for_bind("192.168.2.10")
    assert made and policy.token is not None and len(policy.token) >= 24
    assert policy.token_ok(policy.token) and not policy.token_ok("x") \
        and not policy.token_ok(None)
    assert AccessPolicy.for_bind("127.0.0.1", token="t" * 16)[0].token_ok("t" * 16)
    with pytest.raises(ValueError, match="unknown command"):
        AccessPolicy.for_bind("127.0.0.1", commands=["reboot"])


def test_the_rate_limiter_gives_a_burst_then_the_rate() -> None:
    t = [0.0]
    limiter = RateLimiter(1.0, 2, max_keys=2, clock=lambda: t[0])
    assert [limiter.allow("a") for _ in range(4)] == [True, True, False, False]
    t[0] += 1.0
    assert limiter.allow("a") and not limiter.allow("a")
    assert limiter.allow("b") and limiter.allow("c")  # "a" is forgotten beyond max_keys
    assert limiter.allow("a") and limiter.allow("a")
