# expect: ["version", "too large a whole number"]
version: 1000000000000000000000000000000
agents: {count: 2}
