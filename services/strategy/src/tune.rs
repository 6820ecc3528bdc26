//! TEMPORARY tuning switches read from the environment (to be removed).
use std::sync::OnceLock;

static VALUES: OnceLock<Vec<(String, f32)>> = OnceLock::new();

fn values() -> &'static [(String, f32)] {
    VALUES.get_or_init(|| {
        std::env::var("STRATEGY_TUNE")
            .unwrap_or_default()
            .split(',')
            .filter_map(|kv| {
                let (k, v) = kv.split_once('=')?;
                Some((k.to_string(), v.parse().ok()?))
            })
            .collect()
    })
}

pub fn get_or(key: &str, default: f32) -> f32 {
    values()
        .iter()
        .find(|(k, _)| k == key)
        .map_or(default, |(_, v)| *v)
}

pub fn get(key: &str) -> f32 {
    get_or(key, 0.0)
}
