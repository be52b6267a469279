//! orientd's system tests live in `system/` (one test binary, `system`, with a
//! module per area and the shared `support` module); this library is empty and
//! exists only because a package needs a target besides its tests.
