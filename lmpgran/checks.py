"""Value checks shared by every stage: one spelling of each allowed range."""
