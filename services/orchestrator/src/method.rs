//! The methods `tpmddn bench` and the episodes API can run: AWMSystem, its ablations, the
//! baselines (each a stand-in named for the published method it imitates) and the two
//! reference agents.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use tpmddn_core::CoreError;

/// A method to evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// AWMSystem as the paper describes it (BreakLLM, MASMap, LocateLLM, affordance A*, the
    /// Adaptive Error Corrector, the fast policy, StatusMLLM).
    Awm,
    /// The fast-tempo specialist policy alone (a stand-in for DDN): no decomposition, no map,
    /// no planner; candidate types from the reasoner's reading of the whole instruction.
    DdnLike,
    /// The reasoner called every step (a stand-in for InstructNav): panorama, MASMap,
    /// LocateLLM and a fresh affordance A* plan each step, one action of it taken; no
    /// corrector, no fast policy, no StatusMLLM.
    #[serde(rename = "instructnav-like")]
    InstructNavLike,
    /// MASMap with the fast policy and no LocateLLM (a stand-in for MO-DDN): the nearest
    /// remembered object of the instruction's candidate types, else frontier exploration.
    #[serde(rename = "moddn-like")]
    MoDdnLike,
    /// Uniformly random actions (seeded).
    Random,
    /// Ground-truth shortest paths in the best subtask order: a reference, not an agent.
    Oracle,
    /// AWMSystem with BlockCorrect off.
    AwmNoBlock,
    /// AWMSystem with BeyondCorrect off.
    AwmNoBeyond,
    /// AWMSystem with StatusMLLM off (the subtask LocateLLM chose is declared done when the
    /// fast policy says Done).
    AwmNoStatus,
    /// AWMSystem with the seeded noisy detector instead of the ground-truth one in MASMap.
    AwmNoisy,
}

impl Method {
    /// Every method, in report order.
    pub const ALL: [Method; 10] = [
        Method::Awm,
        Method::DdnLike,
        Method::InstructNavLike,
        Method::MoDdnLike,
        Method::Random,
        Method::Oracle,
        Method::AwmNoBlock,
        Method::AwmNoBeyond,
        Method::AwmNoStatus,
        Method::AwmNoisy,
    ];

    /// The method's name on the command line, the wire and in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Method::Awm => "awm",
            Method::DdnLike => "ddn-like",
            Method::InstructNavLike => "instructnav-like",
            Method::MoDdnLike => "moddn-like",
            Method::Random => "random",
            Method::Oracle => "oracle",
            Method::AwmNoBlock => "awm-no-block",
            Method::AwmNoBeyond => "awm-no-beyond",
            Method::AwmNoStatus => "awm-no-status",
            Method::AwmNoisy => "awm-noisy",
        }
    }

    /// One line on what the method is, for listings and reports.
    pub const fn description(self) -> &'static str {
        match self {
            Method::Awm => {
                "AWMSystem: BreakLLM, MASMap, LocateLLM, affordance A*, Adaptive Error Corrector, fast policy, StatusMLLM"
            }
            Method::DdnLike => {
                "DDN-like stand-in: the fast policy alone over the whole instruction's candidate types"
            }
            Method::InstructNavLike => {
                "InstructNav-like stand-in: panorama, MASMap, LocateLLM and a new A* plan every step; no corrector, no StatusMLLM"
            }
            Method::MoDdnLike => {
                "MO-DDN-like stand-in: MASMap and the fast policy, nearest candidate object, no LocateLLM"
            }
            Method::Random => "random actions (reference)",
            Method::Oracle => {
                "ground-truth shortest paths (reference, reads the scene's ground truth)"
            }
            Method::AwmNoBlock => "AWMSystem ablation: BlockCorrect off",
            Method::AwmNoBeyond => "AWMSystem ablation: BeyondCorrect off",
            Method::AwmNoStatus => "AWMSystem ablation: StatusMLLM off",
            Method::AwmNoisy => {
                "AWMSystem with the seeded noisy detector instead of the ground-truth detector"
            }
        }
    }

    /// Whether the method is AWMSystem or one of its ablations.
    pub const fn is_awm(self) -> bool {
        matches!(
            self,
            Method::Awm
                | Method::AwmNoBlock
                | Method::AwmNoBeyond
                | Method::AwmNoStatus
                | Method::AwmNoisy
        )
    }

    /// Whether the method is one of the non-oracle baselines (the DDN-, InstructNav- and
    /// MO-DDN-like stand-ins and random): the rows AWMSystem's margin is measured against.
    pub const fn is_baseline(self) -> bool {
        matches!(
            self,
            Method::DdnLike | Method::InstructNavLike | Method::MoDdnLike | Method::Random
        )
    }

    /// Parses a comma-separated list of method names (`awm,random`); `all` is every method.
    /// An unknown name is `InvalidArgument` listing the known ones.
    pub fn parse_list(text: &str) -> Result<Vec<Method>, CoreError> {
        let mut out = Vec::new();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            if part == "all" {
                for m in Method::ALL {
                    if !out.contains(&m) {
                        out.push(m);
                    }
                }
                continue;
            }
            let m: Method = part.parse()?;
            if !out.contains(&m) {
                out.push(m);
            }
        }
        if out.is_empty() {
            return Err(CoreError::invalid_argument("no method given"));
        }
        Ok(out)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = CoreError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let known: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
                CoreError::invalid_argument(format!(
                    "unknown method {s:?}; known methods: {}",
                    known.join(", ")
                ))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_rejected() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>().ok(), Some(m));
        }
        let err = "awm-fast".parse::<Method>().err().map(|e| e.to_string());
        assert!(err.is_some_and(|e| e.contains("awm-fast") && e.contains("ddn-like")));
        let list = Method::parse_list("awm, random,awm").ok();
        assert_eq!(list, Some(vec![Method::Awm, Method::Random]));
        assert_eq!(Method::parse_list("all").map(|l| l.len()).ok(), Some(10));
        assert!(Method::parse_list(" , ").is_err());
        for m in Method::ALL {
            let json = serde_json::to_string(&m).unwrap_or_default();
            assert_eq!(json, format!("\"{}\"", m.name()));
        }
    }
}
