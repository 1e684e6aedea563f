//! Any bytes given to an agent: `wire::decode` answers a packet or an error, never a panic, a
//! hang or an allocation beyond the bytes given; a packet it accepts is taken in by an agent,
//! and encoding it again gives bytes that decode to the same packet.
#![no_main]

use libfuzzer_sys::fuzz_target;
use podsearch::agent::{scenario_digest, wire, Agent};
use podsearch::strategy::BuiltIn;
use std::sync::OnceLock;

fn scenario() -> &'static podsearch::Scenario {
    static SC: OnceLock<podsearch::Scenario> = OnceLock::new();
    SC.get_or_init(|| {
        let text = podsearch::scenario::synthetic_toml(16, 4, 1, 5);
        let mut sc = podsearch::Scenario::parse(&text, std::path::Path::new("fuzz.toml")).unwrap();
        sc.set("coordination", podsearch::params::Value::Text("decentralized"))
            .unwrap();
        sc
    })
}

fuzz_target!(|bytes: &[u8]| {
    let sc = scenario();
    let digest = scenario_digest(sc);
    // the fuzzer may find the digest: give it a head start with the magic, version and digest
    let mut framed = b"PODS".to_vec();
    framed.extend_from_slice(&wire::VERSION.to_le_bytes());
    framed.extend_from_slice(&digest.to_le_bytes());
    framed.extend_from_slice(bytes);
    for b in [bytes, &framed[..]] {
        if let Ok(p) = wire::decode(b, digest, &sc.grid, sc.robots.len()) {
            let again = wire::encode(&p);
            let q = wire::decode(&again, digest, &sc.grid, sc.robots.len()).expect("re-encoded");
            assert_eq!(p, q);
            let mut a = Agent::new(sc, 1, BuiltIn::VoronoiMc).unwrap();
            a.receive(b).expect("accepted once");
            let _ = a.map().unwrap();
        }
    }
});
