//! `stack-tests`: holds no library code; the tests are in `integration/`.
