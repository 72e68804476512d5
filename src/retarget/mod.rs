//! Retargeting (rest-pose-corrected rotation transfer); filled in by a later issue.
