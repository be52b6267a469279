//! orient-wire's integration tests, one test binary: the contract's JSON
//! examples, the JSON DTOs, protobuf, and the float round-trip regression.

mod common;

mod contract_examples;
mod json_dtos;
mod proto;
mod regression_float_roundtrip;
