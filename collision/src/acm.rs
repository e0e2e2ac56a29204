//! The allowed-collision matrix: which pairs of bodies are never checked, which only
//! outside the contacts a task makes on purpose, and the classes their margins and
//! the status report them by.

use crate::body::BodyKind;

/// The classes of pairs, each with its own margin and its own line in the status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PairClass {
    /// Two bodies of one arm.
    SelfArm,
    /// Bodies of two arms.
    Arms,
    /// An arm's body and a support or an obstacle.
    Environment,
    /// The object and anything else.
    Object,
}

impl PairClass {
    /// Every class, in the order the status lists them.
    pub const ALL: [PairClass; 4] = [
        PairClass::SelfArm,
        PairClass::Arms,
        PairClass::Environment,
        PairClass::Object,
    ];

    /// Its name (in configurations and the status).
    pub fn name(self) -> &'static str {
        match self {
            PairClass::SelfArm => "self",
            PairClass::Arms => "arms",
            PairClass::Environment => "environment",
            PairClass::Object => "object",
        }
    }

    /// The class of a pair of bodies; `None` for two fixed bodies (never checked).
    pub fn of(a: &BodyKind, b: &BodyKind) -> Option<PairClass> {
        use BodyKind::*;
        Some(match (a, b) {
            (Object, _) | (_, Object) => PairClass::Object,
            (Link { arm: x, .. }, Link { arm: y, .. }) if x == y => PairClass::SelfArm,
            (Link { .. }, Link { .. }) => PairClass::Arms,
            (Link { .. }, _) | (_, Link { .. }) => PairClass::Environment,
            _ => return None,
        })
    }

    /// Index into per-class tables.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// When a pair is checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// Always.
    Checked,
    /// Never (adjacent links; a scenario's `allow`).
    Allowed,
    /// Except while the grippers touch the object (grasped, and during grasp and
    /// release): a gripper and the object.
    UnlessGripping,
    /// Except while the object rests on or leaves a support (placed, lifted): the
    /// object and a support.
    UnlessResting,
}

/// The contacts the task makes on purpose at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Contacts {
    /// The grippers touch the object (closing, closed, opening).
    pub gripping: bool,
    /// The object touches a support (resting, being placed or lifted).
    pub resting: bool,
}

impl Contacts {
    /// Whether a pair under `rule` is checked now.
    pub fn checks(&self, rule: Rule) -> bool {
        match rule {
            Rule::Checked => true,
            Rule::Allowed => false,
            Rule::UnlessGripping => !self.gripping,
            Rule::UnlessResting => !self.resting,
        }
    }
}

/// Bodies of one arm this many joints apart or fewer are never checked.
pub const SELF_ALLOWED_JOINTS: usize = 2;

/// The default rule of a pair: bodies of one arm at most [`SELF_ALLOWED_JOINTS`]
/// joints apart are allowed (a joint's two bodies overlap at the joint by design, and
/// with one short body between them — a UR's shoulder or wrist — their housings
/// overlap too: a collision there is the arm's own design, not a plan's); a gripper
/// and the object, unless gripping; the object and a support, unless resting;
/// everything else is checked.
pub fn default_rule(a: &BodyKind, b: &BodyKind) -> Rule {
    use BodyKind::*;
    let link = |l: Option<usize>| l.map_or(0, |l| l + 1);
    match (a, b) {
        (
            Link {
                arm: x, link: la, ..
            },
            Link {
                arm: y, link: lb, ..
            },
        ) if x == y && link(*la).abs_diff(link(*lb)) <= SELF_ALLOWED_JOINTS => Rule::Allowed,
        (Link { gripper: true, .. }, Object) | (Object, Link { gripper: true, .. }) => {
            Rule::UnlessGripping
        }
        (Support(_), Object) | (Object, Support(_)) => Rule::UnlessResting,
        _ => Rule::Checked,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(arm: usize, link: Option<usize>, gripper: bool) -> BodyKind {
        BodyKind::Link { arm, link, gripper }
    }

    #[test]
    fn the_default_rules_are_as_stated() {
        // One arm: its base and bodies up to two joints apart are never checked.
        let base = link(0, None, false);
        assert_eq!(default_rule(&base, &link(0, Some(1), false)), Rule::Allowed);
        assert_eq!(default_rule(&base, &link(0, Some(2), false)), Rule::Checked);
        assert_eq!(
            default_rule(&link(0, Some(1), false), &link(0, Some(3), false)),
            Rule::Allowed
        );
        assert_eq!(
            default_rule(&link(0, Some(1), false), &link(0, Some(4), false)),
            Rule::Checked
        );
        // Two arms: always checked, however close their indices.
        assert_eq!(
            default_rule(&link(0, Some(2), false), &link(1, Some(2), false)),
            Rule::Checked
        );
        // The gripper and the object, unless gripping; another link, always.
        let object = BodyKind::Object;
        assert_eq!(
            default_rule(&link(1, Some(5), true), &object),
            Rule::UnlessGripping
        );
        assert_eq!(
            default_rule(&object, &link(1, Some(4), false)),
            Rule::Checked
        );
        // The object and a support, unless resting; an obstacle, always.
        assert_eq!(
            default_rule(&object, &BodyKind::Support(0)),
            Rule::UnlessResting
        );
        assert_eq!(default_rule(&object, &BodyKind::Obstacle(0)), Rule::Checked);
        assert_eq!(
            default_rule(&link(0, Some(0), false), &BodyKind::Support(0)),
            Rule::Checked
        );
    }

    #[test]
    fn contacts_switch_exactly_their_rules() {
        let none = Contacts::default();
        let both = Contacts {
            gripping: true,
            resting: true,
        };
        for rule in [Rule::Checked, Rule::UnlessGripping, Rule::UnlessResting] {
            assert!(none.checks(rule), "{rule:?}");
        }
        assert!(both.checks(Rule::Checked));
        assert!(!both.checks(Rule::UnlessGripping) && !both.checks(Rule::UnlessResting));
        assert!(!none.checks(Rule::Allowed));
    }

    #[test]
    fn classes_and_their_names() {
        let (a, b) = (link(0, Some(1), false), link(1, Some(1), false));
        assert_eq!(
            PairClass::of(&a, &link(0, Some(4), false)),
            Some(PairClass::SelfArm)
        );
        assert_eq!(PairClass::of(&a, &b), Some(PairClass::Arms));
        assert_eq!(
            PairClass::of(&a, &BodyKind::Obstacle(2)),
            Some(PairClass::Environment)
        );
        assert_eq!(
            PairClass::of(&BodyKind::Support(0), &BodyKind::Object),
            Some(PairClass::Object)
        );
        assert_eq!(
            PairClass::of(&BodyKind::Support(0), &BodyKind::Obstacle(0)),
            None
        );
        let names: Vec<_> = PairClass::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(names, ["self", "arms", "environment", "object"]);
        for (i, c) in PairClass::ALL.iter().enumerate() {
            assert_eq!(c.index(), i);
        }
    }
}
